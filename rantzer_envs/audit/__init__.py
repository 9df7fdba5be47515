"""The convergence auditor (issue 5): spurious minima, the exact safe gain and trapped fractions.

Builds on the math core (THEORY.md 5): the paper's bound (6) rules out maxima, not minima; this
package computes what does guarantee convergence for a given scene.
"""

from rantzer_envs.audit.formation import FormationReport, audit_formation
from rantzer_envs.audit.policy_gain import safe_policy_gain
from rantzer_envs.audit.report import AuditReport, audit_scene, default_gain
from rantzer_envs.audit.spectrum import safe_gain, zones_disjoint

__all__ = [
    "AuditReport",
    "FormationReport",
    "audit_formation",
    "audit_scene",
    "default_gain",
    "safe_gain",
    "safe_policy_gain",
    "zones_disjoint",
]
