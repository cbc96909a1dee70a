"""The client's version (the ``cdpr-client`` distribution's; ``User-Agent: cdpr-client/<v>``)."""

__version__ = "0.1.0"
USER_AGENT = f"cdpr-client/{__version__}"
