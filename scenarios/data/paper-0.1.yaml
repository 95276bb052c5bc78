# The paper's mission as hlapf-gcs 0.1 read it, kept so that its results can be
# reproduced bit for bit and compared (EXPERIMENTS.md, sensitivity rows):
# targets with a random direction fly one heading in a straight line, a prior is
# spent once its predicted position was searched in vain, eq. (10) is evaluated
# at each of the 9 cells of eq. (15), and constraint C_c is kept only against
# the other UAVs' positions before the move. Everything else is the paper
# scenario as shipped (paper.yaml).
extends: paper
name: paper-0.1

target_motion:
  heading_model: fixed

iapf:
  prior_expiry: searched
  urp_stencil: field

uavs:
  separation_rule: snapshot
