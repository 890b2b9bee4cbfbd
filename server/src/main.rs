//! The `hexbench` binary: parse the command line, run, map errors to exit codes
//! (2: bad input, 1: other failures).

use clap::Parser;
use hexbench_server::cli::{Cli, dispatch};

/// jemalloc, with its background threads purging freed pages (after its default 10 s decay):
/// the service's memory goes back down after a burst of jobs. glibc's malloc kept the freed
/// run buffers of every worker thread's arena: about 300 MB idle after 20 jobs (issue 21).
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    if let Err(e) = dispatch(cli) {
        eprintln!("hexbench: {e}");
        std::process::exit(e.exit_code());
    }
}
