"""Suite-wide policy: a tool or package the tests need FAILS the run when it is missing.

A test (or a module, through ``pytestmark``) that needs a tool says so with the marker
``@pytest.mark.requires("chromium", ...)`` or calls the ``require_tool`` fixture.  When the
tool is absent the test fails and says how to install it (`make test` installs them all).
Only an explicit opt-out turns that into a skip: ``FACED_TEST_ALLOW_MISSING`` is a
comma-separated list of tool names (or ``all``), e.g.
``FACED_TEST_ALLOW_MISSING=chromium,blender make test`` on a machine without them.
"""

from __future__ import annotations

# Fixtures and the tool policy every folder may use (tests mirror the package tree, so a
# fixture is shared by the folders of the modules it serves rather than kept in one
# folder's conftest).  tests/ is on sys.path (pyproject's pytest `pythonpath`).
pytest_plugins = ["support.tools", "support.data", "support.audio", "support.hid", "support.daemon"]
