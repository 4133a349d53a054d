"""The generator, the glb codec and the take/export code are pure: they import without
pyzmq, websockets or playwright (blocked here), and faced.viewer imports nothing heavy
until used."""

from __future__ import annotations

import subprocess
import sys

BLOCK = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('zmq', 'websockets', 'playwright', 'scipy'):
            raise ImportError(f'blocked: {name}')
sys.meta_path.insert(0, Block())
"""


def test_pure_modules_import_without_adapter_libraries():
    code = BLOCK + """
import faced.character, faced.character.build, faced.character.glb
import faced.export, faced.export.take, faced.export.animation, faced.export.table
import faced.viewer, faced.viewer.messages
data = faced.character.build_head()
assert data[:4] == b'glTF'
print('ok', len(data))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ok")
