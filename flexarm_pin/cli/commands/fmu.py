"""``flexarm fmu ARM.toml -o arm.fmu``: the arm as an FMI 2.0 co-simulation FMU (pythonfmu)."""

from __future__ import annotations

from flexarm_pin.cli.commands.common import add_note

HELP = "build an FMI 2.0 co-simulation FMU of an arm (for Simulink, OpenModelica, FMPy; needs the [fmu] extra)"
INPUTS = ("torques", "motor_angles")  # bridges.cosim.INPUT_KINDS


def configure(p) -> None:
    p.add_argument("arm", help="arm TOML file (its [sensors] become outputs)")
    p.add_argument("-o", "--output", required=True, help="FMU file to write (.fmu)")
    what = "what the host sets: motor torques tau_<i> (default) or angles theta_<i>"
    p.add_argument("--inputs", choices=INPUTS, default="torques", help=what)
    p.add_argument("--outputs", help="comma-separated output names (default: every one; docs/fmu.md lists them)")


def run(args) -> int:
    from flexarm_pin.config.files import read_arm_file
    from flexarm_pin.report.fmu import build_fmu

    outputs = None if args.outputs is None else [name.strip() for name in args.outputs.split(",")]
    out = build_fmu(args.arm, args.output, inputs=args.inputs, outputs=outputs)
    add_note(read_arm_file(args.arm).note())
    print(f"wrote {out}: FMI 2.0 co-simulation, inputs {args.inputs}")
    return 0
