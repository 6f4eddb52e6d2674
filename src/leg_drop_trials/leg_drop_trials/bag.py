"""The trial bag writer lives in ``leg_common.trial_bag`` (the sim bridge writes part bags with it too);
this name stays for the recorder, recovery and users' scripts."""
from __future__ import annotations

from leg_common.trial_bag import (BAG_VERSION, CHUNK_SIZE, LOW_SPACE_MARGIN, PROGRESS_FILE,  # noqa: F401
                                  RESERVE_BYTES, RESERVE_FILE, TopicInfo, TrialBag, TrialExistsError,
                                  refuse_existing, to_bag_qos, typestore_with, ament_share_dirs)
