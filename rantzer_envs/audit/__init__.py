"""The convergence auditor: spurious minima, the exact safe gain and trapped fractions.

Builds on the math core (docs/theory.md, "What is true"): the paper's bound (6) rules out maxima, not
minima; this package computes what does guarantee convergence for a given scene. Scenes are audited
by clusters of overlapping repulsion zones, each point evaluated with only the obstacles near it
(docs/theory.md, "Auditing by clusters"), so maps of thousands of obstacles audit in near-linear time.
"""

from rantzer_envs.audit.formation import FormationReport, audit_formation
from rantzer_envs.audit.report import AuditReport, audit_scene, default_gain
from rantzer_envs.audit.spectrum import safe_gain, zones_disjoint

__all__ = [
    "AuditReport",
    "FormationReport",
    "audit_formation",
    "audit_scene",
    "default_gain",
    "safe_gain",
    "zones_disjoint",
]
