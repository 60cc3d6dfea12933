"""Lock-step runtime of the in-air-capturing simulation (see docs/runtime-contract.md)."""
from pathlib import Path

__version__ = "0.1.0"


def software_version() -> str:
    """'iac_runtime <version>' plus the git commit of the checkout when there is one (read from .git, no git call):
    written into every bag (recorder and monolithic bag writer alike)."""
    v = f'iac_runtime {__version__}'
    root = Path(__file__).resolve().parents[4]
    head = root / '.git' / 'HEAD'
    try:
        ref = head.read_text().strip()
        if ref.startswith('ref: '):
            ref_path = root / '.git' / ref[5:]
            commit = ref_path.read_text().strip() if ref_path.exists() else ''
            if not commit:
                packed = (root / '.git' / 'packed-refs')
                for line in packed.read_text().splitlines() if packed.exists() else []:
                    if line.endswith(ref[5:]):
                        commit = line.split()[0]
        else:
            commit = ref
        if commit:
            v += f' ({commit[:12]})'
    except OSError:
        pass
    return v
