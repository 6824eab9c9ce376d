//! (plan: being written for issue 5.)
