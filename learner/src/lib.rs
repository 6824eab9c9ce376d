//! devvfs learner: the algorithms of the thesis (chapter 2, appendix A) over batches of
//! experience, whatever carrier brought them, and the in-process runner.
