"""The render child: ``python -m pamtwin.render JOB_JSON RESULT_PATH`` (see :func:`pamtwin.render.jobs.render`)."""
import sys

from pamtwin.render.jobs import child_main

sys.exit(child_main(sys.argv[1:]))
