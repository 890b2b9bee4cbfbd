//! The `hexbench` binary: parse the command line, run, map errors to exit codes
//! (2: bad input, 1: other failures).

use clap::Parser;
use hexbench_server::cli::{Cli, dispatch};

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
