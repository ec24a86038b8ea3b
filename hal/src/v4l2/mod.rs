//! The camera, UVC through V4L2 (module docs to come).
