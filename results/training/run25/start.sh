#!/usr/bin/env bash
# Run 25: run 24's recipe (the contact-force peak term in push episodes only) at training seed 2, from run 2's 14.1M,
# in logs/ppo/G1Fall-v0_25.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 25 17106272 2
