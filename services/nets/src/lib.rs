//! devvfs nets: the burn modules (actor and critic MLPs, goal-conditioned nets, Q-networks, RND),
//! action distributions and checkpoints, shared so that actors infer with exactly what learners train.
