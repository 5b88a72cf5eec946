"""proact: proactive, safe human-robot co-assembly.

The robot infers what the human worker is about to do (intention) and where the task
stands (progress on an AND/OR graph), moves ahead to help (CFS planning), and a safety
controller (SSA) keeps it clear of the body parts that must not be touched.
"""

from proact.errors import ProactError

__version__ = "0.1.0"

__all__ = ["ProactError", "__version__"]
