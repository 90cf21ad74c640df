//! `groundstation`: see `app::cli`.

use std::process::ExitCode;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    let mut stdout = std::io::stdout().lock();
    match app::cli::run(std::env::args_os(), &mut stdout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<clap::Error>() {
            Some(clap_error) => {
                // With nowhere to write the message, the exit status still says it.
                clap_error.print().ok();
                ExitCode::from(u8::try_from(clap_error.exit_code()).unwrap_or(2))
            }
            None => {
                eprintln!("error: {}", message(&e));
                ExitCode::FAILURE
            }
        },
    }
}

/// The error and its causes, each cause once: a library error that already names its source
/// (`file: cannot read: reason`) is not followed by the reason again.
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}
