"""Child process of the tests test_fmu_state_restored_in_a_new_process...: restore a serialised FMU state
into a fresh instance and print the outputs of the next 80 steps (floats as hex, so equality is bit for
bit). PLANT is linear_motor (default) or flexible_axis: it selects the input sequence and the outputs.

Usage: restore_state.py UNZIP_DIR FMI_VERSION STATE_FILE TIME [PLANT]
"""

import json
import sys
from pathlib import Path

from fmpy import read_model_description


def next_rows(plant: str, s):
    if plant == "flexible_axis":
        from flexible_axis_harness import motion_input

        return s.run(motion_input(80, offset=57), 0.01)
    from test_linear_motor_fmi import stick_slip_input

    return s.run(stick_slip_input(80, offset=57), 0.01)


def main() -> None:
    unzip_dir, version, state_file, time = Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3]), float(sys.argv[4])
    plant = sys.argv[5] if len(sys.argv) > 5 else "linear_motor"
    if plant == "flexible_axis":
        from flexible_axis_harness import Sim
    else:
        from linear_motor_harness import Sim
    s = Sim(unzip_dir, read_model_description(str(unzip_dir)), version)
    s.initialise()
    deserialise = s.fmu.deSerializeFMUstate if version == 2 else s.fmu.deserializeFMUState
    state = deserialise(state_file.read_bytes())
    s.fmu.setFMUState(state)
    s.fmu.freeFMUState(state)
    s.time = time
    rows = next_rows(plant, s)
    s.free()
    print(json.dumps([[v.hex() if isinstance(v, float) else v for v in row] for row in rows]))


if __name__ == "__main__":
    main()
