fn main() {
    std::process::exit(gridray::cli::main());
}
