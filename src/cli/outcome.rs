//! The `--json` object of a run (`schemas/run.schema.json`): the outcome of the command, or its
//! error, with what ran, how long it took and where the time went.

use serde_json::{Value, json};

use crate::error::Error;
use crate::pipeline::outcome::Outcome;
use crate::profile::Profile;

/// The run's JSON object, one line: `status` is `ok`, `failed` (the command wrote what it could
/// and ends with `error`, as a render with failed frames does) or `error` (nothing done).
pub fn run_json(o: &Outcome, seconds: f64, profile: &Profile, error: Option<&Error>) -> String {
    let error = error.map(|e| (e.render(super::flag), e.exit_code()));
    run_object(o, seconds, profile, error)
}

/// The run's JSON object for a command line clap refused (no subcommand ran).
pub fn usage_json(message: &str, exit_code: i32) -> String {
    run_object(&Outcome::default(), 0.0, &Profile::default(), Some((message.to_string(), exit_code)))
}

fn run_object(o: &Outcome, seconds: f64, profile: &Profile, error: Option<(String, i32)>) -> String {
    let status = match error {
        None => "ok",
        Some(_) if o.outputs.is_empty() => "error",
        Some(_) => "failed",
    };
    let error = error.map_or(Value::Null, |(message, exit_code)| json!({ "message": message, "exit_code": exit_code }));
    let run = json!({
        "format": "windcap-run",
        "version": 1,
        "windcap": env!("CARGO_PKG_VERSION"),
        "command": o.command,
        "arguments": std::env::args().skip(1).collect::<Vec<_>>(),
        "status": status,
        "outputs": o.outputs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "counts": o.counts,
        "warnings": o.warnings.iter().map(|w| crate::error::render_options(w, super::flag)).collect::<Vec<_>>(),
        "failed_frames": o.failed_frames,
        "seconds": seconds,
        "profile": profile,
        "error": error,
    });
    run.to_string()
}
