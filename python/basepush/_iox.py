"""iceoryx2 as every basepush process sets it up.

* Its log level is raised to errors (``IOX2_LOG_LEVEL`` in the environment still wins).
* :func:`config` is the iceoryx2 configuration of ``ipc_types::ipc::iceoryx2_config()``
  on the Rust side: the file named by ``$BASEPUSH_ICEORYX2_CONFIG`` when it is set,
  else iceoryx2's built-in defaults, given explicitly. iceoryx2 would otherwise look for
  ``config/iceoryx2.toml`` in the working directory (and the user's and
  ``/etc/iceoryx2/``) and, finding none, print "No config file was loaded".
"""

import os

import iceoryx2 as iox2

iox2.set_log_level_from_env_or(iox2.LogLevel.Error)

#: The environment variable naming an iceoryx2 TOML file for every basepush process.
ICEORYX2_CONFIG_ENV = "BASEPUSH_ICEORYX2_CONFIG"

_config = None


def config():
    """The iceoryx2 configuration of this installation (loaded once)."""
    global _config
    if _config is None:
        path = os.environ.get(ICEORYX2_CONFIG_ENV)
        if path is None:
            _config = iox2.config.default()
        else:
            try:
                _config = iox2.config.from_file(iox2.FilePath.new(path))
            except Exception as e:
                raise RuntimeError(
                    f"cannot load the iceoryx2 configuration {path} "
                    f"(named by ${ICEORYX2_CONFIG_ENV}): {e!r}"
                ) from e
    return _config
