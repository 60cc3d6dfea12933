"""Executable of the prescribed vehicle type: `python -m iac_vehicle_nodes.prescribed_node --ros-args -r __node:=<name>
--params-file <file>` (parameter: config_file; see vehicle_node.py and README.md)."""
from iac_core.config import VehicleType

from .vehicle_node import typed_executable

PrescribedNode, make_participant, main = typed_executable(VehicleType.PRESCRIBED)

if __name__ == '__main__':
    raise SystemExit(main())
