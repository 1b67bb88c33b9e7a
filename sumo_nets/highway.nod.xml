<nodes>
    <node id="south" x="0.00" y="-400.00" type="priority"/>
    <node id="north" x="0.00" y="400.00" type="priority"/>
</nodes>
