//! (spec: being written for issue 5.)
