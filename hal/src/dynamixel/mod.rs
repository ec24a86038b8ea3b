//! The hand over serial: Dynamixel Protocol 1.0, AX-12 (see the module docs to come).
