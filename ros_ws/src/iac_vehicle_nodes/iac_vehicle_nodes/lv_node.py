"""Executable of the lv vehicle type: `python -m iac_vehicle_nodes.lv_node --ros-args -r __node:=<name>
--params-file <file>` (parameter: config_file; see vehicle_node.py and README.md)."""
from iac_core.config import VehicleType

from .vehicle_node import typed_executable

LvNode, make_participant, main = typed_executable(VehicleType.LV)

if __name__ == '__main__':
    raise SystemExit(main())
