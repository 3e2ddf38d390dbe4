//! Track file formats: articulation text logs and CSV, streamed and validated line by line.
