"""Write a half-precision copy of a flow-net checkpoint (safetensors + its JSON sidecar).

    .venv/bin/python scripts/weights_to_f16.py out/preset_study/paper/flow-adapter.safetensors weights/paper/

The loader (companion/flow-net/src/checkpoint.rs) widens F16 tensors to F32, so a large preset ships at
half its size; docs/TRAINING.md measures what the rounding changes.
"""
import json
import shutil
import struct
import sys
from pathlib import Path

import numpy as np


def main(src: Path, out_dir: Path) -> None:
    raw = src.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    body = raw[8 + n :]
    meta = header.pop("__metadata__", None)
    names = sorted(header)
    chunks, offset, new = [], 0, {}
    for name in names:
        h = header[name]
        if h["dtype"] != "F32":
            sys.exit(f"{src}: tensor {name} is {h['dtype']}, expected F32")
        a, b = h["data_offsets"]
        x = np.frombuffer(body[a:b], dtype="<f4").astype("<f2")
        if not np.isfinite(x).all():
            sys.exit(f"{src}: tensor {name} overflows F16")
        data = x.tobytes()
        new[name] = {"dtype": "F16", "shape": h["shape"], "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    if meta is not None:
        new["__metadata__"] = meta
    head = json.dumps(new, separators=(",", ":")).encode()
    head += b" " * (-len(head) % 8)
    out_dir.mkdir(parents=True, exist_ok=True)
    dst = out_dir / src.name
    dst.write_bytes(struct.pack("<Q", len(head)) + head + b"".join(chunks))
    shutil.copy(src.with_suffix(".json"), out_dir / src.with_suffix(".json").name)
    print(f"wrote {dst} ({dst.stat().st_size / 1e6:.1f} MB, from {len(raw) / 1e6:.1f} MB)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))
