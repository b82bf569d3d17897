//! The two boards' UARTs as embedded-io `Read`/`Write`/`ReadReady`: any
//! HAL's UART that implements those traits plugs into the link the same
//! way. Registers from the Arm CMSDK APB UART and the nRF51 Reference
//! Manual (see `../shared/reference/qemu-machines.md`).

use core::convert::Infallible;
use core::ptr::{read_volatile, write_volatile};

fn rd(addr: usize) -> u32 {
    // SAFETY: a memory-mapped UART register of this board.
    unsafe { read_volatile(addr as *const u32) }
}

fn wr(addr: usize, v: u32) {
    // SAFETY: as `rd`.
    unsafe { write_volatile(addr as *mut u32, v) }
}

/// MPS2-AN386's UART0 (CMSDK APB UART).
#[cfg(not(microbit))]
pub struct Uart {
    base: usize,
}

#[cfg(not(microbit))]
impl Uart {
    const DATA: usize = 0x00;
    const STATE: usize = 0x04;
    const CTRL: usize = 0x08;
    const BAUDDIV: usize = 0x10;
    const TX_FULL: u32 = 1;
    const RX_FULL: u32 = 2;

    /// UART0, TX and RX enabled.
    pub fn take() -> Self {
        let base = 0x4000_4000;
        wr(base + Self::BAUDDIV, 16);
        wr(base + Self::CTRL, 0b11);
        Uart { base }
    }

    fn ready(&self) -> bool {
        rd(self.base + Self::STATE) & Self::RX_FULL != 0
    }

    fn get(&mut self) -> u8 {
        rd(self.base + Self::DATA) as u8
    }

    fn put(&mut self, b: u8) {
        while rd(self.base + Self::STATE) & Self::TX_FULL != 0 {}
        wr(self.base + Self::DATA, u32::from(b));
    }
}

/// The micro:bit's UART0 (nRF51822).
#[cfg(microbit)]
pub struct Uart {
    base: usize,
}

#[cfg(microbit)]
impl Uart {
    const STARTRX: usize = 0x000;
    const STARTTX: usize = 0x008;
    const RXDRDY: usize = 0x108;
    const TXDRDY: usize = 0x11C;
    const ENABLE: usize = 0x500;
    const RXD: usize = 0x518;
    const TXD: usize = 0x51C;

    /// UART0, enabled, both directions started.
    pub fn take() -> Self {
        let base = 0x4000_2000;
        wr(base + Self::ENABLE, 4);
        wr(base + Self::STARTRX, 1);
        wr(base + Self::STARTTX, 1);
        Uart { base }
    }

    fn ready(&self) -> bool {
        rd(self.base + Self::RXDRDY) != 0
    }

    fn get(&mut self) -> u8 {
        wr(self.base + Self::RXDRDY, 0);
        rd(self.base + Self::RXD) as u8
    }

    fn put(&mut self, b: u8) {
        wr(self.base + Self::TXD, u32::from(b));
        while rd(self.base + Self::TXDRDY) == 0 {}
        wr(self.base + Self::TXDRDY, 0);
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = Infallible;
}

impl embedded_io::ReadReady for Uart {
    fn read_ready(&mut self) -> Result<bool, Infallible> {
        Ok(self.ready())
    }
}

impl embedded_io::Read for Uart {
    /// At least one byte, waiting for it; as many as are there.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let mut n = 0;
        for slot in buf.iter_mut() {
            if n > 0 && !self.ready() {
                break;
            }
            while !self.ready() {}
            *slot = self.get();
            n += 1;
        }
        Ok(n)
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        for &b in buf {
            self.put(b);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}
