<!-- Vehicle types of the highway loop (thesis ch. 3). NPVs: IDM car following and the LC2013 lane-change
     model (SUMO's MOBIL-like model); values measured to work here (shared/notes/sumo-libsumo-facts.md).
     lcSpeedGain 0.1 / lcKeepRight 5 keep the lane-dependent speeds of toolkit's per-lane limits: measured
     over 10 episodes of 60 s with 15-20 NPVs, lane counts right->left went 5.7/5.4/6.2 -> 4.6/5.7/7.0 with
     ~2 lane changes per episode and mean speeds 19.2/23.9/28.3 m/s (defaults 1/1: 1.2/5.7/10.4).
     The ego's speed and lanes are commanded by the behavior executor (speed mode 0, lane-change mode 0);
     its accel/decel bound what SUMO reports, the executor enforces its own limits; speedFactor 2 lets it
     be inserted above the slow lanes' limits (insertion checks compare against lane limit x factor). -->
<additional>
    <vType id="npv" vClass="passenger" length="5.0" width="1.8" minGap="2.5"
           carFollowModel="IDM" tau="1.2" accel="2.0" decel="4.5" emergencyDecel="9.0" delta="4"
           laneChangeModel="LC2013" lcSpeedGain="0.1" lcKeepRight="5.0"
           maxSpeed="40" speedDev="0" color="0,160,255"/>
    <vType id="ego" vClass="passenger" length="5.0" width="1.8" minGap="2.5"
           carFollowModel="IDM" tau="1.0" accel="3.0" decel="6.0" emergencyDecel="9.0"
           laneChangeModel="LC2013" maxSpeed="36" speedFactor="2" speedDev="0" color="0,200,0"/>
</additional>
