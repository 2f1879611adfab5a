"""examples/bridge_vehicle.ssd stays valid SSP 1.0 and carries what each checked tool needs: fmpy
and libcosim read the standard part; OMSimulator also needs its own org.openmodelica annotation on
the system (a weakly coupled system with a fixed-step master), without which it refuses the SSP.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import make_ssp  # noqa: E402  (examples/ is on sys.path, see conftest.py)

SSD = Path(make_ssp.SSD)
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}


def test_ssd_is_schema_valid_with_the_omsimulator_annotation(fmu_dir, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    ssp = make_ssp.build_ssp(fmu_dir, tmp_path / "bridge_vehicle.ssp")
    read_ssd(str(ssp), validate=True)  # the SSP 1.0 schema, as fmpy ships it
    system = ET.parse(SSD).getroot().find("ssd:System", NS)
    ann = system.findall("ssd:Annotations/ssc:Annotation", NS)
    assert [a.get("type") for a in ann] == ["org.openmodelica"]
    master = ann[0].find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master is not None and master.get("description") == "oms-ma"
    # The same macro step as make_ssp.py's default run (1 ms).
    assert float(master.get("stepSize")) == 1e-3
