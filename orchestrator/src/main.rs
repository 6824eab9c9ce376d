//! `orchestrator`: submit, plan, watch and replay devvfs jobs (being written for issue 5).

fn main() {
    eprintln!("orchestrator: not built yet (issue 5)");
    std::process::exit(2);
}
