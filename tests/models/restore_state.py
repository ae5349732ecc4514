"""Child process of the tests test_fmu_state_restored_in_a_new_process...: restore a serialised FMU state
into a fresh instance and print the outputs of the next 80 steps (floats as hex, so equality is bit for
bit). PLANT is linear_motor (default) or flexible_axis: it selects the harness (input sequence, outputs).

Usage: restore_state.py UNZIP_DIR FMI_VERSION STATE_FILE TIME [PLANT]
"""

import json
import sys
from pathlib import Path

from fmpy import read_model_description
from plants import HARNESSES


def main() -> None:
    unzip_dir, version, state_file, time = Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3]), float(sys.argv[4])
    plant = sys.argv[5] if len(sys.argv) > 5 else "linear_motor"
    harness = HARNESSES[plant]
    s = harness.Sim(unzip_dir, read_model_description(str(unzip_dir)), version)
    s.initialise()
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    state = deserialise(state_file.read_bytes())
    s.fmu.setFMUState(state)
    s.fmu.freeFMUState(state)
    s.time = time
    rows = s.run(harness.motion_input(80, offset=57), 0.01)
    s.free()
    print(json.dumps([[v.hex() if isinstance(v, float) else v for v in row] for row in rows]))


if __name__ == "__main__":
    main()
