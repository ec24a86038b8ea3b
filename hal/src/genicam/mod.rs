//! The camera, GenICam (GigE Vision / USB3 Vision) through Aravis (module docs to come).
