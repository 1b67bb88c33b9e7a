<!-- Routes around the loop: 20 laps (~83 km) from either edge, more than any 60 s episode can use. -->
<routes>
    <route id="loop_east" edges="east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west"/>
    <route id="loop_west" edges="west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east west east"/>
</routes>
