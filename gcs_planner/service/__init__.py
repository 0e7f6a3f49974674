"""The operator service: REST API over the whole chain, its page, and persistence."""

from gcs_planner.service.app import create_app
from gcs_planner.service.settings import Settings, get_settings

__all__ = ["Settings", "create_app", "get_settings"]
