//! What the onboard stream did, as the summary prints it: a leaf that
//! imports nothing of the stream.

use super::segments::MAX_PIECE_S;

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
    /// Underruns (the MCU slowed to rest for want of segments), the time
    /// it stood at rest in them, the time its clock was set back to run
    /// late segments whole, and how long after the plan's end, by the
    /// MCU's wall clock, the motion ended (`None`: not seen to end).
    pub underruns: u32,
    pub at_rest_s: f64,
    pub set_back_s: f64,
    pub finished_late_s: Option<f64>,
    /// Ticks the lead's dwell was taken after its start (it is timed to
    /// be: not a late segment).
    pub lead_set_back: u32,
    /// Late takes were lost on the line (their faults and the statuses'
    /// record of the last): the mirror no longer follows the MCU.
    pub unfollowed: bool,
    /// The clock fit: MCU ticks per host second, as the tool scheduled
    /// by; the rate the round trips measured (`None`: they spanned too
    /// short a time); the MCU's nominal rate; the fit's bounds, as
    /// fractions of it.
    pub ticks_per_s: f64,
    pub measured_per_s: Option<f64>,
    pub nominal_hz: f64,
    pub bounds: (f64, f64),
    /// Ticks whose every duty equalled the host's, of those reported.
    pub matched: u32,
    pub reported: u32,
    /// Curves (paths, orientations) sent as Hermite pieces, and the
    /// steepest step of acceleration where two meet: its axis, units/s².
    pub curves: usize,
    pub steps: Option<(String, f64)>,
    /// `--trace`: where, and how many ticks it holds.
    pub trace: Option<(String, u32)>,
    /// `follow`: targets sent to the MCU's tracker (no segments).
    pub targets: Option<u64>,
}

impl std::fmt::Display for OnboardReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "mcu: {}", self.mcu)?;
        match self.targets {
            Some(n) => writeln!(
                f,
                "sent {n} targets to the MCU's tracker in {} blocks ({} sent again, {} naks)",
                self.blocks, self.retransmits, self.naks
            )?,
            None => writeln!(
                f,
                "uploaded {} of {} segments in {} blocks ({} sent again, {} naks)",
                self.sent, self.segments, self.blocks, self.retransmits, self.naks
            )?,
        }
        if self.curves > 0 {
            let steps = match &self.steps {
                Some((axis, a)) => format!(
                    "; where two meet the acceleration steps by up to {a:.1}/s² (axis \"{axis}\")"
                ),
                None => String::new(),
            };
            writeln!(
                f,
                "paths: {} moves as cubic Hermite pieces of at most {} ms (each starts at the velocity the one before ends with{steps})",
                self.curves,
                (MAX_PIECE_S * 1000.0).round()
            )?;
        }
        match self.measured_per_s {
            None => writeln!(
                f,
                "clock: {:.3} MCU ticks per host second, nominal (the round trips spanned under the 2 s a fit needs)",
                self.ticks_per_s
            )?,
            Some(m) if (m - self.ticks_per_s).abs() > 1e-9 => writeln!(
                f,
                "clock: {m:.3} MCU ticks per host second measured, {:.2} of nominal, beyond the fit's bounds ({} to {} of nominal): the tool scheduled by {:.3}",
                m / self.nominal_hz.max(1.0),
                self.bounds.0,
                self.bounds.1,
                self.ticks_per_s
            )?,
            Some(m) => writeln!(f, "clock: {m:.3} MCU ticks per host second")?,
        }
        if self.late > 0 {
            writeln!(
                f,
                "late: {} segments or changes of pace reached the MCU after their start (by up to {} ticks)",
                self.late, self.late_ticks
            )?;
        }
        if self.underruns > 0 || self.set_back_s > 0.0 {
            let mut parts = Vec::new();
            if self.underruns > 0 {
                parts.push(format!(
                    "underruns: {}, {:.2} s at rest",
                    self.underruns, self.at_rest_s
                ));
            }
            if self.set_back_s > 0.0 {
                parts.push(format!(
                    "late segments run whole, the clock set back {:.2} s",
                    self.set_back_s
                ));
            }
            if let Some(late) = self.finished_late_s {
                parts.push(format!("motion finished {late:.2} s late"));
            }
            writeln!(f, "{}", parts.join("; "))?;
        }
        writeln!(
            f,
            "telemetry: {} of {} ticks equal to the plan",
            self.matched, self.reported
        )?;
        if let Some((path, rows)) = &self.trace {
            if self.matched == self.reported && *rows == self.reported {
                writeln!(
                    f,
                    "trace: {rows} ticks in {path}, proved: the MCU's fold of every tick's duties equals the host's"
                )?;
            } else {
                writeln!(
                    f,
                    "trace: {rows} ticks in {path}, not proved: the MCU's telemetry equals it for {} of {} ticks",
                    self.matched, self.reported
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_line_never_shows_a_bound_as_a_measurement() {
        let line = |used: f64, measured: Option<f64>| {
            let r = OnboardReport {
                ticks_per_s: used,
                measured_per_s: measured,
                nominal_hz: 1000.0,
                bounds: (0.75, 1.25),
                ..OnboardReport::default()
            };
            r.to_string()
                .lines()
                .find(|l| l.starts_with("clock: "))
                .unwrap_or_default()
                .to_string()
        };
        assert_eq!(
            line(987.5, Some(987.5)),
            "clock: 987.500 MCU ticks per host second"
        );
        let held = line(750.0, Some(601.25));
        assert!(
            held.starts_with("clock: 601.250 MCU ticks per host second measured, 0.60 of nominal")
                && held.ends_with("(0.75 to 1.25 of nominal): the tool scheduled by 750.000"),
            "{held}"
        );
        assert!(line(1000.0, None).contains("nominal (the round trips spanned under"));
    }
}
