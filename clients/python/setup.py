"""Generates the rovis.v1 message and gRPC modules from the repository's proto/ while the
package is built, so the stubs always match the contract the server was built from."""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PROTO_ROOT = HERE.parent.parent / "proto"


class BuildWithStubs(build_py):
    def run(self):
        import grpc_tools
        from grpc_tools import protoc

        protos = sorted(str(path) for path in (PROTO_ROOT / "rovis" / "v1").glob("*.proto"))
        if not protos:
            raise SystemExit(f"no .proto files under {PROTO_ROOT}: build from the rovis repository")
        out = Path(self.build_lib)
        out.mkdir(parents=True, exist_ok=True)
        well_known = Path(grpc_tools.__file__).parent / "_proto"
        arguments = [
            "grpc_tools.protoc",
            f"-I{PROTO_ROOT}",
            f"-I{well_known}",
            f"--python_out={out}",
            f"--pyi_out={out}",
            f"--grpc_python_out={out}",
            *protos,
        ]
        if protoc.main(arguments) != 0:
            raise SystemExit("grpc_tools.protoc failed on " + " ".join(protos))
        # The generated modules import each other as rovis.v1.*: a subpackage of this one.
        (out / "rovis" / "v1" / "__init__.py").write_text('"""Generated from proto/rovis/v1."""\n')
        super().run()


setup(cmdclass={"build_py": BuildWithStubs})
