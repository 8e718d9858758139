# One coordination decision taken on a fault-clear trigger.
std_msgs/Header header
uint64 decision_id
uint64 event_id
string[] dc_ids
float64[] q                 # chosen on/off per dc_id
float64 ta_chosen           # estimated Total Action of the chosen combination
float64 ta_all_off          # estimated Total Action with every DC off
float64[] ta_candidates     # estimate for every evaluated combination
uint8[] candidates          # evaluated combinations, row-major [n_candidates x n_dc], 0/1
string[] excluded_dc_ids    # out of service or silent: forced off, left out of the search
float64 inference_time_s
string model_id
float64 switch_delay_s      # the switching delay (s after clearing) a delay-aware model decided
                            # for (tac.runtime.switch_delay); NaN: a delay-blind model
# Authentication (tac.runtime.auth): the coordinator's Ed25519 signature over key_id, decision_id,
# event_id, dc_ids, q and header.stamp (not the estimates).
string[] partial_channels   # y0's channels not wholly measured (repaired, none measured, or
                            # filled with the training mean: tac.runtime.capture); empty: all
string key_id
uint8[] signature
