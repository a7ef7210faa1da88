fn main() -> std::process::ExitCode {
    cbmot::cli::main()
}
