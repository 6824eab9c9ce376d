//! (launcher: being written for issue 5.)
