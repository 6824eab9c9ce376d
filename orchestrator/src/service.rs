//! (service: being written for issue 5.)
