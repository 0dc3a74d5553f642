use std::process::ExitCode;

fn main() -> ExitCode {
    match porekit::cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(porekit::pipeline::exit_code(&err))
        }
    }
}
