"""Child process of test_fmu_state_restored_in_a_new_process...: restore a serialised FMU state into a
fresh instance and print the outputs of the next 80 steps (floats as hex, so equality is bit for bit).

Usage: restore_state.py UNZIP_DIR FMI_VERSION STATE_FILE TIME
"""

import json
import sys
from pathlib import Path

from fmpy import read_model_description
from linear_motor_harness import Sim
from test_linear_motor_fmi import stick_slip_input


def main() -> None:
    unzip_dir, version, state_file, time = Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3]), float(sys.argv[4])
    s = Sim(unzip_dir, read_model_description(str(unzip_dir)), version)
    s.initialise()
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    state = deserialise(state_file.read_bytes())
    s.fmu.setFMUState(state)
    s.fmu.freeFMUState(state)
    s.time = time
    rows = s.run(stick_slip_input(80, offset=57), 0.01)
    s.free()
    print(json.dumps([[v.hex() if isinstance(v, float) else v for v in row] for row in rows]))


if __name__ == "__main__":
    main()
