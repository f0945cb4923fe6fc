import sys

from tasks.campaign.run import main

sys.exit(main())
