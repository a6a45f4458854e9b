//! The `windcap` binary: parses the command line, runs it, maps the outcome to an exit code
//! (0 success, 2 usage, 3 bad input, 4 missing or failing external tool, 5 I/O).

use clap::Parser;

// Counts what is allocated, for the peaks of `--json`'s profile.
#[global_allocator]
static ALLOCATOR: windcap::profile::Counting = windcap::profile::Counting;

fn main() {
    // Past a file-size limit (`ulimit -f`) a write should fail with an error windcap reports,
    // not kill the process half way.
    #[cfg(unix)]
    // SAFETY: ignoring a signal is async-signal-safe and done before any other thread starts.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let cli = windcap::cli::args::Cli::try_parse().unwrap_or_else(|e| {
        windcap::cli::usage_error(&e);
        e.exit()
    });
    if let Err(err) = windcap::cli::run(cli) {
        eprintln!("windcap: error: {}", err.render(windcap::cli::flag));
        std::process::exit(err.exit_code());
    }
}
