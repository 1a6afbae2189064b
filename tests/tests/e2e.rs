//! End-to-end tests: rovisd on real sockets, driven through the typed client, the CLI and raw HTTP.

mod e2e {
    mod bad_input;
    mod binaries;
    mod cameras;
    mod faults;
    mod frames;
    mod health;
    mod security;
}
