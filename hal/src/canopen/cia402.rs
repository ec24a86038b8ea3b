//! The CiA 402 drive state machine seen from the controller: the statusword decoded to
//! the eight states (CiA 402-2 Table 30) and the controlword that moves a drive one
//! transition toward what the controller wants (Table 28), as pure functions.

/// Controlword commands (bits 7, 3, 2, 1, 0; the other bits zero).
pub mod controlword {
    /// Shutdown: transitions 2, 6, 8 (to Ready to switch on).
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on: transition 3 (to Switched on).
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation: transition 4 (to Operation enabled).
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Quick stop: transitions 7, 10, 11.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Disable voltage: transitions 7, 9, 10, 12 (to Switch on disabled).
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Fault reset: transition 15, on the rising edge of bit 7.
    pub const FAULT_RESET: u16 = 0x0080;
}

/// The states of the CiA 402 power drive state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveState {
    /// Not ready to switch on (initialising; leaves by itself).
    NotReadyToSwitchOn,
    /// Switch on disabled (no power to the motor).
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage on, no torque).
    SwitchedOn,
    /// Operation enabled: the drive follows its targets.
    OperationEnabled,
    /// Quick stop active: braking on the quick-stop ramp.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl DriveState {
    /// The state a statusword reports, by the masks of CiA 402-2 Table 30 (bits 6, 5, 3,
    /// 2, 1, 0); `None` for a combination the table does not define.
    pub fn from_statusword(sw: u16) -> Option<Self> {
        // xxxx xxxx x0xx 0000 and its relatives: bit 5 (quick stop) only matters where
        // the table gives it.
        match (sw & 0x004F, sw & 0x006F) {
            (0x0000, _) => Some(Self::NotReadyToSwitchOn),
            (0x0040, _) => Some(Self::SwitchOnDisabled),
            (_, 0x0021) => Some(Self::ReadyToSwitchOn),
            (_, 0x0023) => Some(Self::SwitchedOn),
            (_, 0x0027) => Some(Self::OperationEnabled),
            (_, 0x0007) => Some(Self::QuickStopActive),
            (0x000F, _) => Some(Self::FaultReactionActive),
            (0x0008, _) => Some(Self::Fault),
            _ => None,
        }
    }
}

/// What the controller wants of a drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Want {
    /// Operation enabled, following the targets.
    Operation,
    /// Out of operation: a quick stop runs to its end, otherwise voltage off. A drive
    /// that dropped out of operation is left here until the operator recovers it.
    Disabled,
    /// Leave Fault (a rising edge of bit 7), then as [`Want::Operation`].
    FaultReset,
}

/// The controlword that moves a drive in `state` one transition toward `want`, given the
/// controlword sent last (for the rising edge of fault reset). `state` is `None` when the
/// statusword is not one the table defines: then the drive is told to disable voltage.
pub fn step(state: Option<DriveState>, want: Want, last: u16) -> u16 {
    use DriveState as S;
    use controlword as cw;
    let Some(state) = state else { return cw::DISABLE_VOLTAGE };
    match (want, state) {
        (Want::FaultReset, S::Fault) => {
            // The edge: bit 7 low for one cycle, then high.
            if last & cw::FAULT_RESET != 0 { cw::DISABLE_VOLTAGE } else { cw::FAULT_RESET }
        }
        // In Fault or its reaction the controlword is ignored; zero arms the next reset edge.
        (_, S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn) => cw::DISABLE_VOLTAGE,
        // A quick stop is never cut short: disabling voltage mid-ramp would let the axis coast.
        (_, S::QuickStopActive) => cw::QUICK_STOP,
        (Want::Disabled, _) => cw::DISABLE_VOLTAGE,
        (Want::Operation | Want::FaultReset, S::SwitchOnDisabled) => cw::SHUTDOWN,
        (Want::Operation | Want::FaultReset, S::ReadyToSwitchOn) => cw::SWITCH_ON,
        (Want::Operation | Want::FaultReset, S::SwitchedOn | S::OperationEnabled) => cw::ENABLE_OPERATION,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    // CiA 402-2 Table 30, written as the bit patterns of the spec (bits 6..0, 'x' = any).
    const TABLE: [(&str, DriveState); 8] = [
        ("x0xx0000", DriveState::NotReadyToSwitchOn),
        ("x1xx0000", DriveState::SwitchOnDisabled),
        ("x01x0001", DriveState::ReadyToSwitchOn),
        ("x01x0011", DriveState::SwitchedOn),
        ("x01x0111", DriveState::OperationEnabled),
        ("x00x0111", DriveState::QuickStopActive),
        ("x0xx1111", DriveState::FaultReactionActive),
        ("x0xx1000", DriveState::Fault),
    ];

    fn matches(pattern: &str, sw: u16) -> bool {
        // The pattern's characters are bits 7..0.
        pattern.chars().rev().enumerate().all(|(bit, c)| match c {
            '0' => sw & (1 << bit) == 0,
            '1' => sw & (1 << bit) != 0,
            _ => true,
        })
    }

    #[test]
    fn statusword_decoder_agrees_with_the_cia402_table_for_every_word() {
        let mut defined = 0u32;
        for sw in 0..=u16::MAX {
            let expected: Vec<_> = TABLE.iter().filter(|(p, _)| matches(p, sw)).map(|(_, s)| *s).collect();
            assert!(expected.len() <= 1, "table patterns overlap at {sw:#06x}");
            assert_eq!(DriveState::from_statusword(sw), expected.first().copied(), "statusword {sw:#06x}");
            defined += u32::from(!expected.is_empty());
        }
        // Spot checks of words real drives send (bit 9 remote, bit 4 voltage enabled).
        assert_eq!(DriveState::from_statusword(0x0250), Some(DriveState::SwitchOnDisabled));
        assert_eq!(DriveState::from_statusword(0x0231), Some(DriveState::ReadyToSwitchOn));
        assert_eq!(DriveState::from_statusword(0x1637), Some(DriveState::OperationEnabled));
        assert_eq!(DriveState::from_statusword(0x0217), Some(DriveState::QuickStopActive));
        assert_eq!(DriveState::from_statusword(0x0218), Some(DriveState::Fault));
        assert!(defined > 0 && defined < 65536);
    }

    #[test]
    fn step_walks_the_enable_path_of_table_28() {
        use DriveState as S;
        use controlword as cw;
        let w = Want::Operation;
        assert_eq!(step(Some(S::SwitchOnDisabled), w, 0), cw::SHUTDOWN);
        assert_eq!(step(Some(S::ReadyToSwitchOn), w, 0x06), cw::SWITCH_ON);
        assert_eq!(step(Some(S::SwitchedOn), w, 0x07), cw::ENABLE_OPERATION);
        assert_eq!(step(Some(S::OperationEnabled), w, 0x0F), cw::ENABLE_OPERATION);
        assert_eq!(step(Some(S::QuickStopActive), w, 0x0F), cw::QUICK_STOP);
        assert_eq!(step(Some(S::Fault), w, 0x0F), cw::DISABLE_VOLTAGE);
        assert_eq!(step(None, w, 0x0F), cw::DISABLE_VOLTAGE);
        assert_eq!(step(Some(S::OperationEnabled), Want::Disabled, 0x0F), cw::DISABLE_VOLTAGE);
        // Fault reset: low, high, low, high ... until the drive leaves Fault.
        assert_eq!(step(Some(S::Fault), Want::FaultReset, 0x00), 0x80);
        assert_eq!(step(Some(S::Fault), Want::FaultReset, 0x80), 0x00);
        assert_eq!(step(Some(S::SwitchOnDisabled), Want::FaultReset, 0x80), cw::SHUTDOWN);
    }
}
