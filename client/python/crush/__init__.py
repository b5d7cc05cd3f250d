"""crush: a Python client of crushd, the crushing-simulation service (docs/api.md, "Python").

    import crush
    client = crush.connect("127.0.0.1:50051")            # token=..., tls=True as needed
    study = client.submit("scenes/quick/single_grain.json", realizations=3)
    for event in client.watch(study):                   # until the study is finished
        print(event["sequence"], event["kind"])
    psd = client.distribution(study, height=0.025)      # aggregated: a DataFrame, fits in .attrs
    series = client.series(study["name"] + "/jobs/0")   # a DataFrame (frame=False: dicts)

The generated modules crush.v1.*_pb2 are made at build time (client/python/CMakeLists.txt).
"""
from crush.client import Client, CrushError, connect
from crush.messages import to_python

__all__ = ["Client", "CrushError", "connect", "to_python"]
