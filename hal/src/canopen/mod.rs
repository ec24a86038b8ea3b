//! The arm over CAN: CANopen CiA 402 drives (see the module docs to come).
