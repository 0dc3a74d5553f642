use std::process::ExitCode;

fn main() -> ExitCode {
    // Run the command on a worker of the thread pool (sized by RAYON_NUM_THREADS, default one
    // per core), so the many short parallel loops of a time step start without waking a
    // sleeping main thread each time.
    let result = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(porekit::cli::run),
        Err(_) => porekit::cli::run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(porekit::pipeline::exit_code(&err))
        }
    }
}
