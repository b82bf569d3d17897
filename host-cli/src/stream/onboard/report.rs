//! What the onboard stream did, as the summary prints it: a leaf that
//! imports nothing of the stream.

use super::segments::MAX_LINEAR_S;

/// What the onboard stream did, for the summary.
#[derive(Debug, Default, Clone)]
pub struct OnboardReport {
    /// The MCU's identity, as a sentence.
    pub mcu: String,
    /// Segments planned, and sent.
    pub segments: usize,
    pub sent: usize,
    /// Blocks sent, and sent again.
    pub blocks: u64,
    pub retransmits: u64,
    /// Naks received.
    pub naks: u64,
    /// Segments and changes of pace the MCU reported late, and by how many
    /// ticks at most (as the mirror took them).
    pub late: u64,
    pub late_ticks: u32,
    /// The clock fit: MCU ticks per host second.
    pub ticks_per_s: f64,
    /// Ticks whose every duty equalled the host's, of those reported.
    pub matched: u32,
    pub reported: u32,
    /// Moves with no closed form on the link, sent as linear pieces.
    pub linear_moves: usize,
}

impl std::fmt::Display for OnboardReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "mcu: {}", self.mcu)?;
        writeln!(
            f,
            "uploaded {} of {} segments in {} blocks ({} sent again, {} naks)",
            self.sent, self.segments, self.blocks, self.retransmits, self.naks
        )?;
        if self.linear_moves > 0 {
            writeln!(
                f,
                "linear: {} moves as {} ms linear pieces (paths, orientations, keyed eases, S-curves and time-synchronized moves whose axes' shapes differ have no closed form on the link; sync = \"phase\" on axes without max_jerk gives one)",
                self.linear_moves,
                (MAX_LINEAR_S * 1000.0).round()
            )?;
        }
        writeln!(
            f,
            "clock: {:.3} MCU ticks per host second",
            self.ticks_per_s
        )?;
        if self.late > 0 {
            writeln!(
                f,
                "late: {} segments or changes of pace reached the MCU after their start (by up to {} ticks)",
                self.late, self.late_ticks
            )?;
        }
        writeln!(
            f,
            "telemetry: {} of {} ticks equal to the plan",
            self.matched, self.reported
        )
    }
}
