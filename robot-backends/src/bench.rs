//! Stepping benchmark (not a test): the SimHandle against a plain Python loop, and a 1 kHz
//! control loop through the handle. `mantis bench sim` prints it.
