"""The Rerun SDK imported with its file sink's own error messages off.

The SDK reads RUST_LOG once, when it is imported. Its file sink logs a failed write (a full disk) from
Rust, a line that no Python filter reaches, while the master reports that failure itself in one line
`Error: ...`. Unless RUST_LOG is set already, the SDK is imported here with that one source silenced
(its other messages kept from the warn level up), and the environment restored after, so that the
processes this one starts (the viewer) see it as it was.
"""

import os

if "RUST_LOG" in os.environ:
    import rerun  # noqa: F401 - the user's filter applies
else:
    os.environ["RUST_LOG"] = "warn,re_log_encoding::rrd::file_sink=off"
    try:
        import rerun  # noqa: F401
    finally:
        del os.environ["RUST_LOG"]
