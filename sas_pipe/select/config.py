"""SelectConfig: select's settings are the fit's (sas_pipe/model/config.py), named here as the
stage's config like every other stage's."""

from sas_pipe.model.config import SelectConfig

__all__ = ["SelectConfig"]
