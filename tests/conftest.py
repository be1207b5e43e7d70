"""Suite-wide settings.

The disk cache of built band fields (``vpf_sym.control._field_cache``) is off for the whole
suite: no test may depend on a warm cache, none may read the user's ``~/.cache``, and tests
that patch stand-in builders or build parameters must build what they patched. Set here, at
import, so that subprocesses of CLI tests inherit it; the cache tests enable it on their own
temporary folders (``monkeypatch.setenv``).
"""

import os

os.environ["VPF_CACHE_DIR"] = "off"
