//! (job: being written for issue 5.)
