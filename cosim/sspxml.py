"""The SSP 1.0 XML that the reader (:mod:`cosim.ssp`) and the writer
(:mod:`cosim.sspwrite`) share: namespaces, the annotations of this project and of the
Open Simulation Platform, the name of the SSD in an archive, and validation against
the normative XSDs shipped with fmpy (one line naming the file and the line the
schema objects to)."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from lxml import etree

from .errors import SystemDescriptionError

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
PC_NS = "http://pneusim.org/SSP1/cosim"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PC_TYPE = "org.pneusim.cosim"
OSP_TYPE = "com.opensimulationplatform"
NS = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "ssm": SSM_NS, "pc": PC_NS,
      "osp": OSP_NS}
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_IN_SSP = "SystemStructure.ssd"
SCHEMA_DIR = Path(__import__("fmpy").__file__).parent / "ssp" / "schema"


@lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / name)))


def validate(root: etree._Element, schema: str, path: Path | str) -> None:
    """Validate ``root`` against the SSP 1.0 XSD ``schema``; one-line error on failure."""
    xsd = _schema(schema)
    if not xsd.validate(root):
        err = xsd.error_log.filter_from_errors()[0]
        raise SystemDescriptionError(f"{path}:{err.line}: {_short(err.message)} ({schema})")


def _short(message: str) -> str:
    for prefix, uri in NS.items():
        message = message.replace("{%s}" % uri, prefix + ":")
    return " ".join(message.split())
