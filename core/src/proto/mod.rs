//! Byte-exact encoders and streaming decoders for servo-controller
//! protocols: Pololu Maestro, Lynxmotion SSC-32, ROBOTIS Dynamixel
//! Protocol 2.0, HiWonder LX-16A and Feetech STS/SCS; and servoease's own
//! link to a microcontroller that executes the motion ([`link`]).
//!
//! Encoders write into a caller's buffer and return how many bytes they
//! wrote. Decoders are fed bytes one at a time ([`push`](maestro::Decoder::push)):
//! each call returns `None` while a frame is incomplete, `Some(Ok(frame))`
//! for a good frame, and `Some(Err(e))` for a bad one, after which the
//! decoder has already resynchronized (dropped the bad frame's first byte
//! and rescanned what it held). They never read past their fixed buffers
//! and never panic, whatever they are fed.
//!
//! ```
//! use servoease::proto::maestro::{self, Command, Framing};
//! let mut buf = [0u8; 8];
//! // Maestro user's guide: 1500 µs on channel 0 is 84 00 70 2E.
//! let n = maestro::encode(&Command::SetTarget { channel: 0, target: 6000 }, Framing::Compact, &mut buf)?;
//! assert_eq!(&buf[..n], &[0x84, 0x00, 0x70, 0x2E]);
//! # Ok::<(), servoease::proto::CodecError>(())
//! ```

use core::fmt;

pub mod dynamixel;
pub mod feetech;
pub mod link;
pub mod lx16a;
pub mod maestro;
pub mod ssc32;

/// A streaming decoder: fed bytes one at a time, it hands back each frame
/// as its last byte arrives. Implemented by every protocol's `Decoder`.
///
/// ```
/// use servoease::proto::{Decoder, maestro};
/// let mut d = maestro::Decoder::new(false);
/// let mut frames = 0;
/// // Two Set Target commands in one buffer.
/// d.feed(&[0x84, 0, 0x70, 0x2E, 0x84, 1, 0x70, 0x2E], |f| {
///     assert!(f.is_ok());
///     frames += 1;
/// });
/// assert_eq!(frames, 2);
/// ```
pub trait Decoder {
    /// What a good frame decodes to.
    type Frame;

    /// Feeds one byte: `None` while a frame is incomplete, `Some(Ok(frame))`
    /// for a good one, `Some(Err(e))` for a bad one (the decoder has already
    /// resynchronized).
    fn push(&mut self, byte: u8) -> Option<Result<Self::Frame, CodecError>>;

    /// A further frame the last byte completed, if the protocol can end two
    /// at once (the Maestro's, after a bad byte); `None` by default.
    fn poll(&mut self) -> Option<Result<Self::Frame, CodecError>> {
        None
    }

    /// Feeds `bytes`, handing every frame (or error) to `f` in order.
    fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(Result<Self::Frame, CodecError>))
    where
        Self: Sized,
    {
        for &b in bytes {
            let mut r = self.push(b);
            while let Some(x) = r {
                f(x);
                r = self.poll();
            }
        }
    }
}

/// What went wrong encoding or decoding a frame.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum CodecError {
    /// The output buffer is too small for the frame.
    BufferTooSmall,
    /// A value does not fit the field the protocol gives it (channel above
    /// 127, target above 16383, too many parameters, …).
    OutOfRange,
    /// A frame's checksum or CRC does not match its contents.
    Checksum,
    /// A frame is not well formed (bad length, a data byte where a command
    /// byte belongs, an unknown command, bad ASCII).
    Malformed,
    /// A frame is longer than the decoder's buffer.
    TooLong,
}

impl fmt::Display for CodecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CodecError::BufferTooSmall => "output buffer too small",
            CodecError::OutOfRange => "value out of range for the protocol",
            CodecError::Checksum => "checksum mismatch",
            CodecError::Malformed => "malformed frame",
            CodecError::TooLong => "frame longer than the decoder's buffer",
        })
    }
}

impl core::error::Error for CodecError {}

/// Appends bytes to a caller's buffer.
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Writer { buf, len: 0 }
    }

    pub(crate) fn byte(&mut self, b: u8) -> Result<(), CodecError> {
        let slot = self
            .buf
            .get_mut(self.len)
            .ok_or(CodecError::BufferTooSmall)?;
        *slot = b;
        self.len += 1;
        Ok(())
    }

    pub(crate) fn bytes(&mut self, bs: &[u8]) -> Result<(), CodecError> {
        let end = self
            .len
            .checked_add(bs.len())
            .ok_or(CodecError::BufferTooSmall)?;
        let dst = self
            .buf
            .get_mut(self.len..end)
            .ok_or(CodecError::BufferTooSmall)?;
        dst.copy_from_slice(bs);
        self.len = end;
        Ok(())
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The bytes written from `from` on.
    pub(crate) fn written(&self, from: usize) -> &[u8] {
        self.buf.get(from..self.len).unwrap_or(&[])
    }

    /// Overwrites a byte already written.
    pub(crate) fn set(&mut self, at: usize, b: u8) -> Result<(), CodecError> {
        if at >= self.len {
            return Err(CodecError::BufferTooSmall);
        }
        let slot = self.buf.get_mut(at).ok_or(CodecError::BufferTooSmall)?;
        *slot = b;
        Ok(())
    }
}

/// `~(sum of bytes) & 0xFF`: the checksum of LX-16A and Feetech frames.
pub(crate) fn inverted_sum(bytes: &[u8]) -> u8 {
    !bytes.iter().fold(0u8, |s, &b| s.wrapping_add(b))
}

/// The bytes a decoder holds while it looks for a frame.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub(crate) struct Window<const N: usize> {
    buf: heapless::Vec<u8, N>,
}

impl<const N: usize> Default for Window<N> {
    fn default() -> Self {
        Window::new()
    }
}

impl<const N: usize> Window<N> {
    pub(crate) const fn new() -> Self {
        Window {
            buf: heapless::Vec::new(),
        }
    }

    /// Appends a byte; when full, the oldest byte is dropped first and
    /// `Err(TooLong)` reported.
    pub(crate) fn push(&mut self, b: u8) -> Result<(), CodecError> {
        if self.buf.is_full() {
            self.drop_front(1);
            let _ = self.buf.push(b);
            return Err(CodecError::TooLong);
        }
        let _ = self.buf.push(b);
        Ok(())
    }

    pub(crate) fn as_slice(&self) -> &[u8] {
        &self.buf
    }

    pub(crate) fn drop_front(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        let rest: heapless::Vec<u8, N> = self.buf.iter().skip(n).copied().collect();
        self.buf = rest;
    }

    pub(crate) fn clear(&mut self) {
        self.buf.clear();
    }

    /// After parsing the `total` bytes at the front: a good frame is taken
    /// out, a bad one loses its first byte so the rest is rescanned; either
    /// way the window is then realigned on `header`.
    pub(crate) fn settle<T>(
        &mut self,
        r: Result<T, CodecError>,
        total: usize,
        header: &[u8],
    ) -> Result<T, CodecError> {
        self.drop_front(if r.is_ok() { total } else { 1 });
        self.align(header);
        r
    }

    /// Drops bytes until the window starts with (a prefix of) `header`.
    pub(crate) fn align(&mut self, header: &[u8]) {
        loop {
            let buf = self.as_slice();
            let n = buf.len().min(header.len());
            if buf.get(..n) == header.get(..n) {
                return;
            }
            self.drop_front(1);
        }
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! Feeding helpers for the decoder tests.
    use std::vec::Vec;

    /// Feeds `bytes` one at a time, collecting every result.
    pub(crate) fn feed_all<T, E>(
        mut push: impl FnMut(u8) -> Option<Result<T, E>>,
        bytes: &[u8],
    ) -> Vec<Result<T, E>> {
        bytes.iter().filter_map(|&b| push(b)).collect()
    }
}
