//! The `hisrig` binary: parses the command line and hands over to the library.

fn main() -> std::process::ExitCode {
    // Like any Unix tool, end quietly when the reader of our output goes away
    // (`hisrig ... | head`) instead of panicking on the closed pipe.
    // SAFETY: setting a signal's disposition to the default before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    hisrig::cli::main()
}
