//! devvfs-e2e: helpers for the end-to-end tests in tests/ (spawning the real binaries).
